"""Identification of a mechanism's inertial and friction parameters from measured motion and forces.

* :mod:`~parakin.identification.base`: the base (identifiable) parameters, linear
  combinations of the standard ones, and the base regressor;
* :mod:`~parakin.identification.samples`: random valid samples of the declared workspace;
* :mod:`~parakin.identification.friction`: Coulomb, viscous, offset and rotor-inertia columns;
* :mod:`~parakin.identification.excitation`: exciting periodic trajectories (IPOPT);
* :mod:`~parakin.identification.estimate`: ordinary and weighted least squares with
  standard deviations;
* :mod:`~parakin.identification.consistent`: physically consistent standard parameters (an SDP);
* :mod:`~parakin.identification.data`: a measured CSV (actuator positions and forces or
  currents) to poses, rates and accelerations;
* :mod:`~parakin.identification.run`: the whole path, and the identified inertia file.
"""

from parakin.identification.base import BaseParameters, base_parameters
from parakin.identification.data import Measurement, measurement_from_positions, read_measurements
from parakin.identification.estimate import IdentificationError, LeastSquares, least_squares
from parakin.identification.excitation import ExcitingTrajectory, exciting_trajectory
from parakin.identification.run import (
           Identification,
           identify,
           inertia_file_text,
           write_inertia_file,
)

__all__ = ["BaseParameters", "base_parameters", "Measurement", "measurement_from_positions", "read_measurements",
           "IdentificationError",
           "LeastSquares", "least_squares", "ExcitingTrajectory", "exciting_trajectory", "Identification",
           "identify", "inertia_file_text", "write_inertia_file"]
