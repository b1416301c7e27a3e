"""The bus SDK: everything Zenoh-specific lives in this package.

- `contract`: every key expression, its schema, rate and publisher (the documented interface);
- `schema`: message schemas, msgpack encoding and checked decoding;
- `config`: bus and service configuration from file and environment;
- `service`: the service skeleton (session, liveliness token, signals, logs);
- `router`, `watch`: the `pbdcell router` and `pbdcell watch` tools.
"""
