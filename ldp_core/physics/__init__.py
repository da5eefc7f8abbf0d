"""Inverted-pendulum-on-a-cart physics of LDP (numpy or torch, one implementation)."""
