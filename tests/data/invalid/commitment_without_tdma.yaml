# A broadcast commitment on a random-access channel: receivers cannot count the
# broadcasts they missed without a slot schedule, so the box would go unused.
name: commitment-without-tdma
outer:
  collision:
    form: robust
    commitment: 0.0
comm:
  channel: acoustic
  commitment: 0.75
  acoustic:
    mac: aloha
