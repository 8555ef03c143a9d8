"""Tracking and offline validation: the closed loop (:mod:`.tracking`) and its report (:mod:`.report`)."""
