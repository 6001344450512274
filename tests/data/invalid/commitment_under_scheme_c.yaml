# A broadcast commitment under scheme (c): the single loop plans forces and keeps no
# box, so the commitment would go unused while its receivers' radii are the reachable ones.
name: commitment-under-scheme-c
scheme: c
outer:
  collision:
    form: robust
    commitment: 0.0
comm:
  channel: acoustic
  commitment: 0.75
