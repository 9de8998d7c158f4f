"""fasttrack.studio"""
