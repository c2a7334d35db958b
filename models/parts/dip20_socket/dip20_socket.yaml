# dip20_socket: DIP-20 socket, 7.62 mm row spacing, turned tails.
# Datasheet: Mill-Max 110-43-320-41-001000 (DIP socket, machined contacts, 300 mil rows).
# Written by tools/write_parts.py; the footprint beside it gives the pads and drills.
description: "DIP-20 socket, 7.62 mm row spacing, turned tails"
num_pins: 20
num_pegs: 0
pin_diameter_m: 0.00046
pin_length_m: 0.00318
tip_chamfer_m: 5e-05
body_height_m: 0.0033
body_mass_kg: 0.0014
