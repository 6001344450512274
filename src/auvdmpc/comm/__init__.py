"""Communication between vehicles over a real link (layer 2, docs/communication.md).

* :mod:`auvdmpc.comm.codec`: plan messages as checked, error-bounded frames of bytes;
* :mod:`auvdmpc.comm.channel`: an underwater acoustic broadcast channel (bit rate, TDMA or
  ALOHA, propagation delay, loss, half-duplex);
* :mod:`auvdmpc.comm.trigger`: event-triggered broadcasting.

These modules use :mod:`auvdmpc.network` (messages, the shift rule) and nothing above it.
"""
