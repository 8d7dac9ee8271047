"""Seeing frames: `clraster view` (a live viewer in the browser, server.py), the 8-bit
pictures it and Jupyter show of a frame's channels (pictures.py)."""
