"""The node runtime shared by the stack's nodes (``node_main``): start-up, spin, shutdown; and
the stamp conversions of their messages (``stamps``), the warnings throttled per kind
(``throttle``), and the command-line clients' wait for an answer (``waits``)."""
