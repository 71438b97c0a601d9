# The course's obstacles alone, twice as many: eight 6 cm bars, 10 cm deep, 1 m apart (Sec. 3.2),
# after a 4 m run-up (the full course reaches its obstacles at 5.5 m, after the stairs).
#   hiercontrol run --course-config experiments/courses/obstacles.yaml --cmd-vel 2.2
start: 4.0
segments:
  - kind: obstacles
    length: 8.0
