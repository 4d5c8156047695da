# Tests: unit tests of host modules, and end-to-end tests that run the snell binary on PoCL.
