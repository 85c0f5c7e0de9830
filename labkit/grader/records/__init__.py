"""Records and pages: the typed records of a run and every file ``labkit grade`` writes from them."""
