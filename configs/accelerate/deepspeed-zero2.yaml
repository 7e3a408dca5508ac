# DeepSpeed ZeRO-2 over the GPUs of one machine (pip install deepspeed); num_processes = GPUs.
compute_environment: LOCAL_MACHINE
distributed_type: DEEPSPEED
deepspeed_config:
  deepspeed_multinode_launcher: standard
  offload_optimizer_device: none
  offload_param_device: none
  zero3_init_flag: false
  zero_stage: 2
num_machines: 1
num_processes: 8
machine_rank: 0
mixed_precision: bf16
rdzv_backend: static
same_network: true
dynamo_config: {dynamo_backend: "NO"}
