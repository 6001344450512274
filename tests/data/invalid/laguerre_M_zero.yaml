# at least one Laguerre function per input
name: laguerre-m-zero
inner:
  laguerre: {a: [0.7, 0.7, 0.7, 0.7, 0.7], M: [3, 0, 3, 3, 3]}
