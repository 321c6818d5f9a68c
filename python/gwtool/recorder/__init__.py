"""Human demonstration recorder: a local web page that drives GuidewireEnv from the keyboard (paper, Human demonstrations)."""
