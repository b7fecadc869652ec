"""Panoramic (equirectangular) depth estimators."""

SPECS: list = []
