"""robosuite's log, kept to what concerns the handover env: the one place where ``robot_envs`` touches it.

``import robosuite`` logs five WARNING records about optional parts of robosuite that the handover scene does not
use: three about a missing private macro file (``robosuite/macros_private.py``, where robosuite reads local
overrides of its settings; the defaults apply without it), one about the optional ``robosuite_models`` package
(extra robot models; the UR5e is built in) and one about the mink whole-body IK example (GR1 humanoids; the pip
wheel does not ship ``robosuite.examples``); and each scene built logs an INFO line naming the controller config
file it loads. The import notices fire at import, before any caller could lower robosuite's log
level: robosuite creates its logger (``robosuite_logs``) while importing and sets its level to
``robosuite.macros.CONSOLE_LOGGING_LEVEL`` then, overriding a level set beforehand. A :class:`logging.Filter`
attached to that logger survives this, so :func:`quiet_robosuite_notices` (called when ``robot_envs`` is
imported) attaches one that drops exactly those six messages and nothing else: any other robosuite record, at any
level, still reaches robosuite's console handler. The scene's own controller config no longer triggers the
controller warnings (``robot_envs.scene``, ``CupHandoverScene``), so nothing else needs silencing.

To see the notices again::

    import logging, robot_envs.logs
    logging.getLogger(robot_envs.logs.ROBOSUITE_LOGGER).removeFilter(robot_envs.logs.NOTICE_FILTER)

(before ``import robosuite``, i.e. before the scene is first imported), or set the environment variable
``ROBOT_ENVS_ROBOSUITE_NOTICES=1``, which leaves robosuite's log untouched.

Plain standard library: importing this module imports neither robosuite nor anything else heavy.
"""

from __future__ import annotations

import logging
import os

#: The name of robosuite's logger (``robosuite.utils.log_utils.ROBOSUITE_DEFAULT_LOGGER``)
ROBOSUITE_LOGGER = "robosuite_logs"

#: The beginnings of the messages dropped: the WARNINGs ``import robosuite`` logs about optional parts the scene
#: does not use, and the INFO line robosuite logs each time a scene loads its controller config
IMPORT_NOTICES: tuple[str, ...] = (
    "No private macro file found!",  # robosuite/macros.py
    "It is recommended to use a private macro file",
    "To setup, run: python ",
    "Could not import robosuite_models.",  # robosuite/__init__.py
    "Could not load the mink-based whole-body IK.",
    "Loading controller configuration from: ",  # robosuite/controllers/composite/composite_controller_factory.py
)

#: Set to 1 to leave robosuite's log as robosuite makes it (the import notices shown)
SHOW_NOTICES_VARIABLE = "ROBOT_ENVS_ROBOSUITE_NOTICES"


class RobosuiteNoticeFilter(logging.Filter):
    """
    Drops robosuite's records at WARNING or below whose message starts with one of ``notices``; passes every other
    record (ERROR and CRITICAL ones always).

    :param notices: the beginnings of the messages to drop
    """

    def __init__(self, notices: tuple[str, ...] = IMPORT_NOTICES) -> None:
        super().__init__()
        self.notices = notices

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.levelno <= logging.WARNING and record.getMessage().startswith(self.notices))


#: The filter that :func:`quiet_robosuite_notices` attaches to robosuite's logger
NOTICE_FILTER = RobosuiteNoticeFilter()


def quiet_robosuite_notices() -> bool:
    """
    Attach :data:`NOTICE_FILTER` to robosuite's logger (once; a second call changes nothing), unless the environment
    variable ``ROBOT_ENVS_ROBOSUITE_NOTICES`` is ``1``.

    :return: whether the filter is attached
    """
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    if os.environ.get(SHOW_NOTICES_VARIABLE, "") == "1":
        return NOTICE_FILTER in logger.filters
    if NOTICE_FILTER not in logger.filters:
        logger.addFilter(NOTICE_FILTER)
    return True
