"""Batch baking on render farms, standard library only (no numpy at import).

``bake_tasks``: one task per scene file and its shell command (any farm); ``flamenco_api``
and ``flamenco_submit``: the Flamenco Manager client and the submitter; ``cli``: the
``ldp farm`` command group. The Flamenco job type itself is ``farm/flamenco/ldp_bake.js``.
"""
