"""The robot side of the cell: plan records, NS-16 model, safety, motion, transfer, simulator.

Pure parts: `records`, `plan_records`, `kinematics`, `frames`, `safety`, `motion`,
`stream_protocol`, `interlock`. Shell modules (sockets): `ftp_client`, `stream_client`,
`sim_controller`.
"""
