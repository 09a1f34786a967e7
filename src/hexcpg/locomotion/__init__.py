"""The controller: gait scheduler, mapping, tracking laws, feedback and touch detection."""
