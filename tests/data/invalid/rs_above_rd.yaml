# the detection radius must exceed the safety distance
name: rs-above-rd
outer:
  collision: {r_s: 7.0, r_d: 6.0}
