"""Tests of kb_expect.client that need no running service."""
