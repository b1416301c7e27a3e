"""Durable state of the services, one SQLite file each (in a volume in production).

A row is acknowledged only once its transaction has committed with `synchronous=FULL`,
so whatever a service has acknowledged survives a crash of that service or of the machine.
"""
