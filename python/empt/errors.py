"""Exception hierarchy of empt.

Every error of empt is one of these classes, all under :class:`EmptError`. Errors raised by the
Rust core arrive as them, with the structured fields of the core error as attributes (``field``,
``value``, ``allowed``, ``t``, ``dof`` ...). Argument and shape errors also derive from
:class:`ValueError`, as python-control does.
"""

from __future__ import annotations


class EmptError(Exception):
    """Base class of every empt error."""

    def __init__(self, message: str = "", **fields):
        super().__init__(message)
        self.fields = dict(fields)
        for k, v in fields.items():
            setattr(self, k, v)


# --- model description and assembly
class ModelError(EmptError):
    """The power-train description is wrong."""


class InvalidParameterError(ModelError, ValueError):
    """A parameter is outside its allowed range; ``.field`` names it, ``.allowed`` the range."""


class ParseError(ModelError, ValueError):
    """The description cannot be read (unknown key, missing field, wrong type)."""


class UnknownComponentError(ModelError, ValueError):
    """A connection or override names a component or port that does not exist."""


class ToothCountError(InvalidParameterError):
    """Planetary tooth counts violate N_ring = N_sun + 2 N_planet."""


class ConnectivityError(ModelError, ValueError):
    """The component graph is not one connected power-train."""


class SteadyStateError(ModelError):
    """No steady operating point exists for the requested load."""


# --- integration
class IntegrationError(EmptError):
    """A simulation could not be completed."""


class StepSizeTooSmallError(IntegrationError):
    """The adaptive step fell below its floor (``.t``, ``.h``, ``.state``: the state whose error
    limited the last step)."""


class StepBudgetError(IntegrationError):
    """The run used more trial steps than ``max_steps`` (``.t``, ``.h``, ``.steps``,
    ``.max_steps``, ``.state``: the state whose error limited the last step). The default budget
    is ``1e5 + 5e6 x (duration + settle)`` steps, 125x what the thesis testbed needs."""


class DivergedError(IntegrationError):
    """The run diverged (``.t`` the time, ``.dof`` the state that blew up, ``.cause``)."""


class NewtonError(IntegrationError):
    """The implicit method's Newton iteration did not converge (``.t``, ``.h``)."""


class InvalidOptionError(IntegrationError, ValueError):
    """A simulation option is invalid (``.field``, ``.value``, ``.allowed``)."""


class UnknownChannelError(IntegrationError, KeyError, ValueError):
    """An output channel that the model does not have was asked for."""

    def __str__(self) -> str:  # KeyError would quote the message
        return Exception.__str__(self)


class MemoryLimitError(EmptError, MemoryError):
    """A request whose memory estimate does not fit (``.what``, ``.bytes``: the estimate,
    ``.available``: the limit, ``.advice``: the way out). Raised before allocating; the limit is
    the available memory, or ``EMPT_MEMORY_LIMIT`` (bytes) when that is set."""


class CancelledError(IntegrationError):
    """The run was interrupted (KeyboardInterrupt or a progress callback)."""


# --- FMI
class FmuBuildError(EmptError, RuntimeError):
    """The FMU runtime library could not be built or found (``.command``: what was run,
    ``.detail``: its output or the reason)."""


# --- signal processing
class SignalError(EmptError):
    """Bad input to the fault-detection pipeline."""


class WrongLengthError(SignalError, ValueError):
    """Arrays of inconsistent length (``.field``, ``.expected``, ``.found``)."""


class NonFiniteError(SignalError, ValueError):
    """NaN or infinity in an input array (``.field``, ``.index``)."""


class NonMonotonicError(SignalError, ValueError):
    """An angle or time axis that is not increasing (``.field``, ``.index``)."""


class SignalParameterError(SignalError, ValueError):
    """A pipeline parameter out of range (``.field``, ``.value``, ``.allowed``)."""


# --- scenarios and I/O (raised from Python)
class ScenarioError(ModelError, ValueError):
    """A scenario file or override is malformed."""


class DataError(SignalError, ValueError):
    """A measurement file is missing a column or has unusable data."""


# --- Monte Carlo sweeps (raised by the core's sweep kernel and by empt.sweep)
class SweepError(ScenarioError):
    """A sweep description is wrong; ``.field`` names the path, parameter or setting."""


class SweepPathError(SweepError):
    """A parameter path addresses nothing in the model or the settings (``.field`` = path)."""


class SweepDistributionError(SweepError):
    """A parameter's distribution is malformed (``.field`` = parameter name)."""


class SweepSettingError(SweepError):
    """A sweep setting is wrong (``.field`` = the setting), or ``out`` holds another sweep."""


class SweepLockedError(SweepSettingError):
    """``out`` is locked by another running sweep (``.pid`` its process, ``.lock`` the file)."""


class SweepDataError(SweepError, DataError):
    """A sweep's results on disk are unusable: an unreadable part, or run indices missing or
    repeated (``.file``, ``.missing``, ``.duplicate``)."""


class RocError(EmptError, ValueError):
    """An ROC curve cannot be computed (no positives, no negatives, unknown column)."""


# --- warnings (``warnings.warn``; pytest's filterwarnings = error makes them fail a test)
class EmptWarning(EmptError, UserWarning):
    """Base class of every warning of empt. It is an :class:`EmptError` too, so that where
    warnings are turned into errors (``-W error``) the error is one of the package's."""


class StallWarning(EmptWarning):
    """A speed-controlled machine did not track its command (``SimulationResult.warnings``)."""


class FaultDepthWarning(EmptWarning):
    """A tooth fault's stiffness drop exceeds the mesh stiffness it is taken from; the core
    clamps the stiffness at zero."""


class NyquistWarning(EmptWarning):
    """A frequency given to the detection pipeline lies above the Nyquist frequency."""


class SweepWarning(EmptWarning):
    """A sweep found something to repair (a bad part on resume, redone)."""


class ModelWarning(EmptWarning):
    """Part of a model description has no effect (e.g. a ``reference`` speed next to a motor's
    own command)."""


__all__ = [name for name, obj in list(globals().items()) if isinstance(obj, type) and issubclass(obj, Exception)]
