"""touchstack.emulators"""
