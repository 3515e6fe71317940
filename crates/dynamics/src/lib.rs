//! Planar multibody dynamics for a free-flying robot (Koningstein, Ullman & Cannon, 1989).
#![cfg_attr(not(feature = "std"), no_std)]
