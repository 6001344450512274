# the detection radius must exceed the safety distance
name: rs-equals-rd
outer:
  collision: {r_s: 6.0, r_d: 6.0}
