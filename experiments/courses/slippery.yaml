# The course's slippery patch alone (friction 0.15, 3 m), after a 4 m run-up on flat ground:
# whether a policy's falls there on the full course come from the patch or from the floating
# blocks before it (experiments/slippery_probe.sh).
#   hiercontrol eval course --course-config experiments/courses/slippery.yaml --starts 100-119
start: 4.0
segments:
  - kind: slippery
    length: 3.0
