# DDP over all GPUs of one machine; set num_processes to the GPU count. For several machines
# set num_machines, machine_rank and main_process_ip/port on each.
compute_environment: LOCAL_MACHINE
distributed_type: MULTI_GPU
num_machines: 1
num_processes: 8
machine_rank: 0
gpu_ids: all
mixed_precision: bf16
rdzv_backend: static
same_network: true
dynamo_config: {dynamo_backend: "NO"}
