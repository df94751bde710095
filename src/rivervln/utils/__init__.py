"""Helpers every layer may use and that import no other layer: the one atomic writer
(:mod:`rivervln.utils.atomic`) and the one way to run many jobs (:mod:`rivervln.utils.parallel`)."""
