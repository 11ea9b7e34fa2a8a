"""Recording: runs written to MCAP with Foxglove's schemas, and read back.

The recorder and reader arrive with the recording work; the package exists now
so that the layout (``fleet -> planners, logs -> envs``) is fixed from the start.
"""

__all__: list[str] = []
