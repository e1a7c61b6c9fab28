//! Characteristic frequencies: mesh, planetary tooth-fault, rolling-bearing (2.15).
