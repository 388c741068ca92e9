//! Placeholder so the test binary compiles on this branch (to be replaced on merge).
