"""Reading and writing cases in their own formats (one module per format), the manual
Fehlersuche log, and the one text-decoding rule. Readers return the records of
:mod:`snoop.data`; which reader reads a case is decided by :mod:`snoop.registry`."""
