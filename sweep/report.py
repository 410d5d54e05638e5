"""Placeholder until the report issue: writes nothing yet."""


def write_report(cfg):
    raise NotImplementedError
