# accelerate launch --config_file configs/accelerate/cpu-1.yaml -m train --config configs/quickstart.yaml
compute_environment: LOCAL_MACHINE
distributed_type: "NO"
use_cpu: true
num_machines: 1
num_processes: 1
mixed_precision: "no"
dynamo_config: {dynamo_backend: "NO"}
