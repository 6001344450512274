# a list is not a scenario
- name: x
- seed: 3
