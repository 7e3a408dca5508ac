# Two CPU processes on one machine (gloo); each process trains on its own shard of every batch.
compute_environment: LOCAL_MACHINE
distributed_type: MULTI_CPU
use_cpu: true
num_machines: 1
num_processes: 2
machine_rank: 0
main_process_ip: 127.0.0.1
main_process_port: 29511
mixed_precision: "no"
dynamo_config: {dynamo_backend: "NO"}
