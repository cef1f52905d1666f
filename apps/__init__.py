"""touchstack.apps"""
