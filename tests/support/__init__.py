"""Helpers shared by the tests: chains, fakes, simulated rigs, service processes; no tests here."""
