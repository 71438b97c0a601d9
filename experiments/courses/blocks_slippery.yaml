# The course's last two segments, the floating blocks then the slippery patch (friction 0.15),
# as on the full course (0.5 m apart), after a 4 m run-up (experiments/slippery_probe.sh).
start: 4.0
segments:
  - kind: floating_blocks
    length: 3.0
  - kind: slippery
    length: 3.0
