# Sourced by robustness_tables.sh and supervisor_tables.sh: the rows of docs/robustness.md's
# push, fault and model-error tables, so both scripts run the same ones.
PUSH_FORCES=(50 100 150)  # N, for 0.1 s from 2.0 s
PUSH_DIRECTIONS=(0 90 180)  # deg: forward, left, backward
# one fault from 2.0 s (SPEC@T[+DUR] where given); the sensor faults first: they are the
# supervisor's
FAULT_SPECS=(encoder_dropout:FR_calf encoder_stuck:FR_calf "encoder_dropout:FR_calf@2.0+0.1"
  free:FR_calf free:FR_hip locked:FR_calf locked:FR_thigh torque_limit=0.5:FR_thigh
  torque_limit=0.5:FR_calf "imu_dropout@2.0+0.1" "imu_dropout@2.0+1.0")
# one model error at a time (docs/robustness.md: the ranges)
MODEL_PERTURBS=(joint_damping=0.5 joint_damping=2 frictionloss=0.2 frictionloss=0.5
  armature=0.003 armature=0.03 motor_strength=0.7 motor_strength=1.3 solref_timeconst=0.005
  solref_timeconst=0.05 solref_dampratio=0.5 cone=elliptic,impratio=10 mass_scale=0.8
  mass_scale=1.2)
fault_at() {  # fault_at SPEC: the spec with its onset (2.0 s unless it names one)
  if [[ $1 == *@* ]]; then echo "$1"; else echo "$1@2.0"; fi
}
row_name() {  # row_name PREFIX TEXT: a file name of TEXT (:=@+, become _)
  echo "$1_$(echo "$2" | tr ':=@+,' '_____')"
}
