"""The seed papers' systems, one package a paper, above the framework: their node types, paper report and
commands, registered through hil's entry-point groups (``hil.nodes``, ``hil.reports``, ``hil.commands``)
as a user's own package would register them. The framework imports none of them (checked by
import-linter, ``docs/architecture.md``)."""
