"""touchstack.perception"""
