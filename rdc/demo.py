"""Placeholder demo until the CORDIC table lands."""


def cordic_table():
    return "rdc-emu: demo pending"
