# DDS types, generated with Cyclone's idlc (see issue: service).
