"""MAVLink 2 over UDP between the emulated firmware and ground stations (see issue 3)."""
