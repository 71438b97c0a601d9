# A short course for the course-rate tests: 1 m of run-up, 2 m of 2 cm uneven ground.
start: 1.0
finish: 0.5
segments:
  - kind: uneven
    length: 2.0
    height: 0.02
