# One GPU. Set grpo.bf16: true in the training config on GPUs that support it.
compute_environment: LOCAL_MACHINE
distributed_type: "NO"
num_machines: 1
num_processes: 1
gpu_ids: "0"
mixed_precision: bf16
dynamo_config: {dynamo_backend: "NO"}
