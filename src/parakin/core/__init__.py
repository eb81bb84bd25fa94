"""The one evaluation policy above the runtime: which evaluator a method calls
(:mod:`~parakin.core.evaluator_table`), which samples are valid
(:mod:`~parakin.core.validity`), how accurate each output is
(:mod:`~parakin.core.accuracy`), the joint limits at run time
(:mod:`~parakin.core.joint_limits`), and what these helpers need of a mechanism
(:mod:`~parakin.core.protocol`).
"""
