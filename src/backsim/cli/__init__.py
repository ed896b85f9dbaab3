"""The ``backsim`` command: argparse and printing only; the studies do the work.

::

    backsim run CASE [--variant NAME] [--out DIR]   one variant: summary, files
    backsim compare CASE [--out DIR]                all variants side by side
    backsim check CASE                              structure of the inverse model
    backsim sweep | optimize | report ...           design studies (see --help)

One module per command (:mod:`backsim.cli.run`, ``compare``, ``check``, ``sweep``,
``optimize``, ``report``), each with a ``register(subparsers)`` function;
:mod:`backsim.cli.main` builds the parser and maps errors to exit codes,
:mod:`backsim.cli.options` holds the options several commands share and
:mod:`backsim.cli.printing` the tables and notes.

Mistakes in the case or the model (and failed simulations) end with a one-paragraph
message on stderr and exit code 2. SIGINT (Ctrl-C) and SIGTERM stop any command within
a second, keep what is finished (the results of a simulation up to the interrupt, a
sweep's finished variants, an optimization's evaluations), say so in one line on
stderr and exit with code 130 (SIGINT) or 143 (SIGTERM). Output files are written
atomically: each goes to a temporary file in its folder first and is renamed into place
when complete.
"""

from backsim.cli.main import entry, main

__all__ = ["entry", "main"]
