"""touchstack.control"""
