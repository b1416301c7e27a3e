"""The robot gateway: plans onto a Comau controller (real or simulated), by FTP or socket, safely."""
