"""Exports of a described mechanism for other programs: a standalone C99 library for a controller
(:mod:`~parakin.export.c_library`, ``parakin export-c``) and a MuJoCo model
(:mod:`~parakin.export.mjcf`, ``parakin export-mjcf``; its tree :mod:`~parakin.export.mjcf_layout`,
its state from parakin's kinematics :mod:`~parakin.export.mjcf_state`, runs in MuJoCo
:mod:`~parakin.export.mujoco_run`)."""
