"""The config layer: TOML (or a dict of the same tables) -> a validated :class:`Config`.

- :mod:`.schema`: the table reader, the key checks and the registry of every declared
  table (:data:`~.schema.SCHEMAS`, from which the configuration reference is generated);
- :mod:`.load`: :func:`load` reads the tables every command shares (``[model]``, ``[road]``
  or ``[forcing]``, ``[simulation]``, ``[metrics]``) and keeps the job tables raw, each
  parsed (and declared) by its job (:meth:`Config.section`);
- :mod:`.inherit`: ``extends = "base.toml"``: the tables merged over the configs a file
  extends, with the file that wrote every key (errors name it), and their TOML text;
- :mod:`.model`: the ``[model]`` table, its parameters, initial state and force elements;
- :mod:`.excitation`: ``[road]`` and ``[forcing]`` per kind;
- :mod:`.scenarios`: the design scenarios of ``[[tune.scenarios]]`` and ``[[sweep.scenarios]]``;
- :mod:`.budget`: the work and memory budgets checked before any work.
"""

from .load import Config, check_step, load

__all__ = ["Config", "check_step", "load"]
