"""Links the host driver reaches a PLazeR SoC over, each a :class:`plazer.device.Transport`.

- :mod:`~plazer.transports.serial`: the ULX3S's UART bridge (``serial:PORT[@BAUD]``).
- :mod:`~plazer.transports.mmio`: the register window mapped into the process (``uio:/dev/uioN``,
  ``mem:0xADDR``).
- :mod:`~plazer.transports.kmod`: the kernel module's ``/dev/plazer`` and its ioctl ABI (``kmod:/dev/plazer``),
  with :mod:`~plazer.transports.kmod_abi` generated from the uapi header by :mod:`~plazer.transports.uapi`.

The simulated SoC's transports live in :mod:`plazer.sim`; :mod:`plazer.devices` resolves ``--device``
strings to all of them.
"""
