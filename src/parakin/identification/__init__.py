"""Identification of a mechanism's inertial and friction parameters from measured motion and forces.

* :mod:`~parakin.identification.base`: the base (identifiable) parameters, linear
  combinations of the standard ones, and the base regressor;
* :mod:`~parakin.identification.samples`: random valid samples of the declared workspace;
* :mod:`~parakin.identification.friction`: Coulomb, viscous, offset and rotor-inertia columns;
* :mod:`~parakin.identification.estimate`: ordinary and weighted least squares with
  standard deviations;
* :mod:`~parakin.identification.data`: a measured CSV (actuator positions and forces or
  currents) to poses, rates and accelerations;
* :mod:`~parakin.identification.identify`: the whole path, and the identified inertia file.
"""
