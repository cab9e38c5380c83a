"""Readers and writers of the files mvmocap meets."""
