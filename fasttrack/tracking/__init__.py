"""fasttrack.tracking"""
