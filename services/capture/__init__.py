"""The capture service: NatNet (Motive), a replayed capture or the in-process simulator, onto the bus."""
