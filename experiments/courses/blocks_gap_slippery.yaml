# blocks_slippery.yaml with 2 m of flat ground between the floating blocks and the slippery
# patch instead of the course's 0.5 m: whether what the blocks leave fades with distance
# (experiments/slippery_probe.sh).
start: 4.0
gap: 2.0
segments:
  - kind: floating_blocks
    length: 3.0
  - kind: slippery
    length: 3.0
